from vah.cli import main

main()

"""`vah render`, `vah animate`, `vah replay` (issue 8): registered here."""

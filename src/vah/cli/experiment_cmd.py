"""`vah experiment`, `vah report` (issue 7): registered here."""

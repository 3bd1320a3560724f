"""Reproductions of the thesis: the Solidworks validation (Ch. 5.3) and the demo (Table 9)."""

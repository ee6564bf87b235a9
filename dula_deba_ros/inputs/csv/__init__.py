"""Posture CSV files: cells, columns and rows of canonical postures."""

"""Figures, animation, tables and the report."""

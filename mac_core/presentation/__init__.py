"""Presentation: figures, grid pictures, the HTML report, the study's report, the lessons."""

"""Measuring the detector: metrics against ground truth, bags evaluated offline, guidance
against the truth, HIL timing figures, plots (matplotlib, imported where drawn).
"""

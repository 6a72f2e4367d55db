"""Bags to numbers and figures."""

"""Lagrange Lab: learn robot dynamics by the Euler-Lagrange method."""

__version__ = "0.1.0"

"""Figures of tether_sim (matplotlib, Agg backend, PNG files)."""

"""Deterministic camera corruptions for frame sequences: frame drop, sunlight, fog, rain."""

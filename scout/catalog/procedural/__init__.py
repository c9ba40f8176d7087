"""Procedural household objects: UV-mapped primitive surfaces, seeded textures, and per-category makers.

``scout.catalog.builtin`` turns them into the built-in catalog source.
"""

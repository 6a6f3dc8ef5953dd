"""Seeing the crane: 3-D markers, the live Foxglove view and animations from bags."""

"""Views: the figures and the Meshcat animation."""

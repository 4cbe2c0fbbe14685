"""eigenpose package."""

"""The simulated robot (SITL): plant physics, sensor models and their settings."""

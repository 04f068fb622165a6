"""The Gymnasium and PettingZoo environments over the physics world."""

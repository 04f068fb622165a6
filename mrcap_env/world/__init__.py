"""The Pymunk world: bodies, joints, traction, events."""

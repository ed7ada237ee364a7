"""What the tabular views draw in the 3D scene: one class per agent's piece of the scene, and
the episodes they play, kept apart from the views' controls."""

"""flexjoint."""

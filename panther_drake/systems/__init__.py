"""Drake LeafSystems wrapping the numerical cores."""

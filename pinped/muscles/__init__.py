"""Hill-type muscles: specs parsed from the model file, path geometry, curves, activation dynamics."""

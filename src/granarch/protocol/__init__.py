"""Protocol layer (above engine): preparing beds, the random initial state and the deposition."""

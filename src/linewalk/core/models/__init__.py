"""Physics as pure functions of plain numbers (SI, temperatures in °C)."""

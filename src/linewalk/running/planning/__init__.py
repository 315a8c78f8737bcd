"""Mission planning with perfect knowledge: the offline optimum (the allocator's yardstick)."""

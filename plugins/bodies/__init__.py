"""Built-in rigid bodies (none yet: the landslide issue adds prescribed and incline_slide)."""

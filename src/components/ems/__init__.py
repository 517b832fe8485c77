"""Energy management: the FC power reference and the battery current limits."""

"""Controllers: PI with saturation and anti-windup, wavelet networks (WNN, RWNN), gain design."""

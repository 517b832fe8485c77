"""Physical constants, with the values the thesis and the MathWorks blocks use."""

GAS_CONSTANT_J_PER_MOL_K = 8.3145
FARADAY_C_PER_MOL = 96485.0
AVOGADRO_PER_MOL = 6.02214076e23
ATM_PA = 101325.0
ZERO_CELSIUS_K = 273.15
H2_MOLAR_MASS_G_PER_MOL = 2.01588
H2_LHV_J_PER_MOL = 241.83e3
NORMAL_MOLAR_VOLUME_L_PER_MOL = 22.414
"""Ideal-gas molar volume at 0 degC and 101.325 kPa (normal litres)."""
"""Lower heating value of hydrogen (the MathWorks block's Delta h0 = 241.83 kJ/mol)."""
LPM_PER_M3_PER_S = 60000.0

"""Minimum-time heading manoeuvres solved numerically with CasADi + Ipopt."""

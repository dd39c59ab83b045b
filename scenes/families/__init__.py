"""Scene families: each module's generate(rng, seed, density) -> Plan."""

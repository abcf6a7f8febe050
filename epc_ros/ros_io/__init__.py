"""The shell's conversions: messages <-> core values, named QoS profiles, parameters, main()."""

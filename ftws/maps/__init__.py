"""Global maps built on the streaming engine: max-K curves and their refinement, fault-tolerant regions,
radial paths, locked-joint fault-tolerant workspaces, critical values and spatial cross-sections."""

"""Tools that drive the node over DDS, never imported by it: bag replay with HIL figures, the
node in a process of its own and a probe for tests and tools."""

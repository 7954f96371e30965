"""A laboratory network on one machine: hosts as Linux network namespaces on a bridge, and a
relay that delays a link (for the tests and benchmarks of a swarm over several hosts)."""

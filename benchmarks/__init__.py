"""skyflock's benchmarks: ``python -m benchmarks [--quick] [--out PATH]``.

Every figure is measured in one run on one machine and printed beside a
baseline measured in the same run (the ratio between them, and the target of
issue 5 where there is one); the table and the raw numbers go to JSON. All DDS
traffic uses the project's loopback-only Cyclone configuration
(``skyflock.comms.config.cyclone_xml``: interface lo, multicast off, the only
peer 127.0.0.1, a discovery tag of the run's own), ddsperf included.

Modules: ``common`` (rows, timing, machine), ``simbench`` (simulation speed,
scaling, memory), ``rotorpy_bench`` (RotorPy side by side), ``ddsbench``
(round trip beside ddsperf, throughput), ``peer`` (the other process of the
DDS benchmarks), ``launchbench`` (16 agent processes). The older probes
``attitude_probe.py`` and ``l1_rate_probe.py`` are separate scripts behind
docs/design.md.
"""

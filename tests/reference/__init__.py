"""Plain-numpy references of ftpf's controller components, kept as test oracles: each is the
equations written directly with numpy and Pinocchio, the way they read in the paper (and the
way ftpf computed them before the law became one allocation-free kernel). The kernels in
``ftpf`` are checked against them for every switch and n = 1..7 (tests/control/test_laws.py)."""

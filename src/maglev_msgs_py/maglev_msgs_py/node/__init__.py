"""What every rig node runs on, below its own logic: the Jazzy ``main()`` (:mod:`.runtime`),
the one-thread spin loop (:mod:`.spinloop`, :mod:`.events`, :mod:`.takes`), parameters,
diagnostics, real-time scheduling (:mod:`.rtsched`, :mod:`.stall`, :mod:`.looplog`),
endpoint pinning (:mod:`.pinning`), the stop request and the parent watch. The
interface itself (topics, messages, wire form) is the package above."""

"""An example controller plugin for TS-LA: energy swing-up with an LQR catch
(:mod:`tsla_swingup.law`; entry point ``swingup = tsla_swingup.law:RECORD``)."""

"""Regions of attraction of any registered controller on the offline core: the largest phi_0
from rest (bisection) and a 2-D map over (phi_0, phidot_0), at given amplifier limits with the
track limit and the end stops (:mod:`.core` the definitions, :mod:`.study` the record,
:mod:`.report` the outputs), and a sampled certificate of a claimed region with its Hoeffding
bound (:mod:`.certify`, :mod:`.certify_report`); ``tsla roa`` and ``tsla roa certify`` the
commands."""

"""Stage 2 of TS-LA: the offline ANFIS trainer (bags or CSV in, a model file out).

- :mod:`.data`: reading and pairing the training data; :mod:`.draw`: the seeded draw and
  the "error obtained"; :mod:`.excitation`: can the data determine the model;
- :mod:`.trainer`: ``train_from_dataset``; :mod:`.records`: the training record
  (``TrainingSummary``, also the model file's metadata); :mod:`.plot`: the learning curve.
"""

"""The paper's reproduction: its numbers (``numbers``), the flights (``reproduction``), the
tables and figures (``report``, ``figures``), the document (``document``), the calibration
of the two fitted laws (``calibrate``)."""

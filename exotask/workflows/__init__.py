"""What the commands do, on top of the data and model layers: one trainer factory (:mod:`.trainer`), one
run-folder writer (:mod:`.rundir`), one task resolver (:mod:`.tasks`), the recordings a config names
(:mod:`.recordings`), reports and plots (:mod:`.reports`, :mod:`.plots`), and the workflows themselves:
:mod:`.fit`, :mod:`.evaluate`, :mod:`.transfer`, :mod:`.inspect`. The CLI is a thin layer over these."""

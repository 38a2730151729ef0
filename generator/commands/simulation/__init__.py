"""What a closed-loop run produces and how it is read: the result values (results), the
diagnosis of a run that blew up (diagnosis), the per-joint summary with its JSON and CSV
files (summary), and the figures (figures). The runs themselves are
:mod:`ctcgen.commands.simulate`."""

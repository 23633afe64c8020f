"""The thesis's chapter 6 beside a reproduction: `page` (the page, `python -m auvjax.experiments.thesis`),
`study_files` (a thesis study's files as the page reads them, the metric mapping), `findings` (the thesis's
findings as rules over numbers), `transcribe` (the one-off transcription of the thesis's numbers into
`chapter6.json`, which ships with the package)."""

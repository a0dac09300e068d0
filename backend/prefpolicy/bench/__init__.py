"""``prefpolicy bench``: speed measured, never asserted in tests.

- :mod:`.runner`: the learner's speed and the bench's report;
- :mod:`.timing`: medians over repeats, shared by every bench;
- :mod:`.fit`, :mod:`.cohort`, :mod:`.storage`: the RankSVM fit, cohorts, snapshots;
- :mod:`.api` and :mod:`.load`: the REST API's latency and throughput, with
  :mod:`.load_client` (aiohttp clients, one connection each) and :mod:`.serve_process`
  (a real server in a child process, shared with the end-to-end tests).
"""

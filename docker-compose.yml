# The container set-up (an image running `prefpolicy serve` on an SQLite volume,
# and a profile with PostgreSQL) is not written yet; run the app with `make run`.
# Kept valid so that `docker compose config` parses it.
services: {}

# Placeholder until the web service lands: the image and services are defined
# together with `prefpolicy serve` (see the README's roadmap). Kept valid so
# that `docker compose config` parses it.
services: {}

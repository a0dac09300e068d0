# The prefpolicy service in containers (see the Dockerfile).
#
#   docker compose up --build            the app on SQLite (volume `data`), http://127.0.0.1:8000
#   docker compose --profile postgres up --build
#                                        also PostgreSQL (volume `pgdata`) and the app on it
#                                        with two worker processes, http://127.0.0.1:8001
#
# POSTGRES_PASSWORD (default "prefpolicy") sets the database password for both.
# Ports are published on the loopback interface only; change the host part to serve a
# network (then serve it over HTTPS behind a proxy, and set FORWARDED_ALLOW_IPS to the
# proxy's address so that the sign-in cookie is Secure and the rate limit sees clients).
#
# A first start prints a one-time sign-in link in the log (docker compose logs app);
# accounts:  docker compose exec app prefpolicy users add NAME

x-app: &app
  build: .
  image: prefpolicy:latest
  restart: unless-stopped

services:
  app:
    <<: *app
    # The image's default command: serve --host 0.0.0.0 --port 8000
    #   --db sqlite:////data/prefpolicy.sqlite
    environment:
      PREFPOLICY_PUBLIC_URL: http://127.0.0.1:8000
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - data:/data

  postgres:
    profiles: [postgres]
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: prefpolicy
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-prefpolicy}
      POSTGRES_DB: prefpolicy
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U prefpolicy -d prefpolicy"]
      interval: 5s
      timeout: 5s
      retries: 10

  app-postgres:
    <<: *app
    profiles: [postgres]
    command: ["serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    environment:
      # Read by every prefpolicy command in this container, serve and users alike.
      PREFPOLICY_DB: postgresql+psycopg://prefpolicy:${POSTGRES_PASSWORD:-prefpolicy}@postgres:5432/prefpolicy
      PREFPOLICY_PUBLIC_URL: http://127.0.0.1:8001
    ports:
      - "127.0.0.1:8001:8000"
    depends_on:
      postgres:
        condition: service_healthy

volumes:
  data:
  pgdata:

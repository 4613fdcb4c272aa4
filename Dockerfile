# syntax=docker/dockerfile:1

# Build stage: the same command scripts/test.sh runs natively.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY crates ./crates
COPY src ./src
COPY build.rs ./
COPY openapi ./openapi
RUN cargo build --release --locked

# Runtime: glibc and libgcc only, no shell, non-root.
FROM gcr.io/distroless/cc-debian12:nonroot
COPY --from=build /src/target/release/reflectance /usr/local/bin/reflectance
# Configuration is by environment; see README "Configuration".
ENV REFLECTANCE_ADDR=0.0.0.0:8080 \
    REFLECTANCE_LOG_FORMAT=json
EXPOSE 8080
# 65532 is the `nonroot` user of the distroless image.
USER 65532:65532
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
    CMD ["/usr/local/bin/reflectance", "healthcheck"]
ENTRYPOINT ["/usr/local/bin/reflectance"]
CMD ["serve"]

# The two cargo runs' package selections, shared by scripts/test.sh and firmware-sim/run.sh so
# both resolve the same features and run.sh reuses the test builds' binaries instead of
# rebuilding part of Burn (a plain `cargo build` of a subset leaves dev-dependencies out of the
# feature resolution). firmware-sim and its host build (defmt-decoder) run in a cargo run of
# their own, in target/ecu-host, so that their dependencies change no feature Burn shares.
MAIN_CRATES=(--workspace --exclude s3m-firmware-sim --exclude s3m-ecu-host --locked)
ECU_CRATES=(-p s3m-firmware-sim -p s3m-ecu-host --locked)

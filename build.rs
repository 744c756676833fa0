//! Prints the one line that says the extra checks did not run, and how to run them: tests
//! named `extra_*` need the shared data and return early without `HEATSEEK_SHARED_DATA`
//! (src/lib.rs). libtest hides what passing tests print, so the line comes from here;
//! cargo shows it on every build of this package, cached or not.

fn main() {
    println!("cargo:rerun-if-env-changed=HEATSEEK_SHARED_DATA");
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("HEATSEEK_SHARED_DATA").is_none() {
        println!(
            "cargo:warning=extra checks not run: the tests named extra_* (all 31 shared poses, \
             fixtures against their source) need the shared data; run them with \
             HEATSEEK_SHARED_DATA=../shared/data cargo test --workspace --release"
        );
    }
}

//! `heatseek`: the command-line front of the heatseek crates. Thin by design: every
//! subcommand parses its flags and calls one library function; the logic lives in the
//! library crates.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd_describe;
mod cmd_eval;
mod cmd_index;
mod cmd_inspect;
mod cmd_query;
mod cmd_sample;
mod cmd_serve;
mod cmd_spectrum;
mod npy;

/// heatseek: a search engine for 3D shapes (scale-invariant heat kernel signatures).
#[derive(Parser)]
#[command(name = "heatseek", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Load mesh files and print their validation report (counts, repairs, topology).
    Inspect(cmd_inspect::Args),
    /// Compute the smallest Laplace-Beltrami eigenpairs of a mesh.
    Spectrum(cmd_spectrum::Args),
    /// Compute HKS / SI-HKS descriptors of a mesh and write arrays and pictures.
    Describe(cmd_describe::Args),
    /// Index a folder of meshes into a library file.
    Index(cmd_index::IndexArgs),
    /// Add mesh files to an existing library.
    Add(cmd_index::AddArgs),
    /// Remove shapes (by source path) from a library.
    Remove(cmd_index::RemoveArgs),
    /// Print a library's parameters, counts per class and skipped files.
    Info(cmd_index::InfoArgs),
    /// Rank a library's shapes for example meshes.
    Query(cmd_query::Args),
    /// Sample a point cloud (area-uniform, seeded) from a mesh's surface.
    Sample(cmd_sample::Args),
    /// Serve the library over HTTP: a query API and a search page.
    Serve(cmd_serve::Args),
    /// Generate synthetic shape families (watertight meshes in posed classes).
    Synth(cmd_eval::SynthArgs),
    /// Generate variants (scaled, bent, noisy, remeshed, split...) of a collection.
    Variants(cmd_eval::VariantsArgs),
    /// Run a retrieval benchmark and write report.md, report.json and SVG plots.
    Eval(cmd_eval::EvalArgs),
    /// Index the bundled library, query the bundled queries, print rankings and a P/R summary.
    Demo(cmd_eval::DemoArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(a) => cmd_inspect::run(a),
        Command::Spectrum(a) => cmd_spectrum::run(a),
        Command::Describe(a) => cmd_describe::run(a),
        Command::Index(a) => cmd_index::run_index(a),
        Command::Add(a) => cmd_index::run_add(a),
        Command::Remove(a) => cmd_index::run_remove(a),
        Command::Info(a) => cmd_index::run_info(a),
        Command::Query(a) => cmd_query::run(a),
        Command::Sample(a) => cmd_sample::run(a),
        Command::Serve(a) => cmd_serve::run(a),
        Command::Synth(a) => cmd_eval::run_synth(a),
        Command::Variants(a) => cmd_eval::run_variants(a),
        Command::Eval(a) => cmd_eval::run_eval(a),
        Command::Demo(a) => cmd_eval::run_demo(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by ": ", each cause left out when the message before it
/// already ends with it (the library errors that wrap another say it in their own text, so
/// `{:#}` printed "cannot train the vocabulary: X: X").
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !out.ends_with(&text) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&text);
        }
    }
    out
}

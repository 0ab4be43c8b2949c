//! Records the git commit the binary is built from (`summary.json`'s `git_commit`), when it is
//! built from a git checkout with `git` on the path; otherwise nothing.

fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/logs/HEAD");
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    println!("cargo:rustc-env=ROBOWIRE_GIT_COMMIT={commit}");
}

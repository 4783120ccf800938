//! `smiarc cleanup`: the iceoryx2 leftovers of one prefix, or of every smiarc prefix no
//! live process uses, and the launcher locks no one holds, removed; with `--dry-run` only
//! listed (what would go, each file by name), nothing removed.

use crate::Error;
use smiarc_ipc::{domain, prefix_lock};

/// Runs `smiarc cleanup [--prefix P] [--dry-run]`, printing what it did (or would do).
pub fn run(prefix: Option<&str>, dry_run: bool) -> Result<(), Error> {
    match prefix {
        Some(p) => one_prefix(p, dry_run),
        None => every_dead_prefix(dry_run),
    }
}

fn one_prefix(prefix: &str, dry_run: bool) -> Result<(), Error> {
    let cfg = domain::config(prefix)?;
    if !dry_run {
        let c = domain::cleanup_dead_nodes(&cfg)?;
        let removed = domain::remove_leftovers(prefix)?;
        println!("dead nodes cleaned: {}; live nodes: {}; leftovers removed: {removed}", c.dead_found, c.alive);
        return Ok(());
    }
    let c = domain::count_nodes(&cfg)?;
    let files = domain::files_of(prefix);
    // the live nodes keep the management segment and the root folder (as without --dry-run)
    if c.alive == 0 {
        for f in &files {
            println!("would remove {f}");
        }
    }
    println!(
        "dry run, nothing removed: dead nodes to clean: {}; live nodes: {}; leftovers to remove: {}",
        c.dead_found,
        c.alive,
        c.alive == 0 && !files.is_empty()
    );
    Ok(())
}

fn every_dead_prefix(dry_run: bool) -> Result<(), Error> {
    let r = domain::sweep_dead_prefixes(dry_run)?;
    for p in &r.removed {
        if dry_run {
            println!("would remove dead prefix {p}: {}", domain::files_of(p).join(" "));
        } else {
            println!("removed dead prefix {p}");
        }
    }
    let locks = prefix_lock::sweep_stale_locks(dry_run);
    if dry_run {
        for l in &locks {
            println!("would remove stale launcher lock {}", l.display());
        }
        println!(
            "dry run, nothing removed: dead prefixes: {}; prefixes in use: {}; stale launcher locks: {}",
            r.removed.len(),
            r.in_use.len(),
            locks.len()
        );
    } else {
        println!(
            "dead prefixes removed: {}; prefixes in use: {}; stale launcher locks removed: {}",
            r.removed.len(),
            r.in_use.len(),
            locks.len()
        );
    }
    Ok(())
}

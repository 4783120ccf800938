//! `smiarc top`: a live terminal monitor of running stacks (ratatui).
//!
//! It attaches to a stack by its prefix and reads only the launcher's health message
//! ([`smiarc_contract::health`], ~10 Hz): the control loop's services get no extra
//! subscriber, so watching changes nothing in the loop's timing. Without `--prefix` it
//! attaches to the one running stack, or lists them to pick from. The live view needs a
//! terminal; `--once` prints one snapshot (`--json`: as JSON) and exits.

pub mod attach;
pub mod error;
pub mod history;
pub mod remote;
pub mod snapshot;
pub mod text;
pub mod view;

use attach::{stacks, Attached};
pub use error::TopError;
use history::History;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::widgets::{Block, Borders, List, ListState};
use std::time::{Duration, Instant};

/// What `smiarc top` was asked.
#[derive(Debug, Clone)]
pub struct TopOptions {
    pub prefix: Option<String>,
    /// Print one snapshot and exit.
    pub once: bool,
    /// With `once`: the snapshot as JSON (else as text).
    pub json: bool,
    /// How long `once` waits for a health message, s.
    pub wait_s: f64,
    /// Watch over Zenoh instead of iceoryx2 (stacks run with `smiarc run --remote`).
    pub zenoh: Option<smiarc_remote::ZenohArgs>,
}

/// Runs `smiarc top` as `o` asks.
pub fn run(o: &TopOptions) -> Result<(), TopError> {
    if let (true, Some(z)) = (o.once, &o.zenoh) {
        return remote::once(o, z);
    }
    if o.once {
        return once(o);
    }
    if !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return Err(TopError::NoTerminal);
    }
    if let Some(z) = &o.zenoh {
        let (prefix, source) = remote::attach(z, o.prefix.as_deref())?;
        let mut terminal = ratatui::try_init()?;
        let r = watch(&mut terminal, Watcher::with_source(&prefix, Box::new(source)));
        ratatui::restore();
        return r.map(|_| ());
    }
    // the one running stack at once (as `--once` takes it); several or none: the list
    let prefix = o.prefix.clone().or_else(|| match stacks().as_slice() {
        [one] => Some(one.clone()),
        _ => None,
    });
    let mut terminal = ratatui::try_init()?;
    let r = interactive(&mut terminal, prefix);
    ratatui::restore();
    r
}

/// The prefix to watch: the given one, the only running stack, or an error listing them.
fn pick(prefix: &Option<String>) -> Result<String, TopError> {
    if let Some(p) = prefix {
        return Ok(p.clone());
    }
    match stacks().as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(TopError::NoStack),
        many => Err(TopError::SeveralStacks(many.to_vec())),
    }
}

/// `--once`: the first health message within `--wait` s; a stack that is still starting
/// on `--prefix` is waited for as long (nothing is opened before it runs there).
fn once(o: &TopOptions) -> Result<(), TopError> {
    let prefix = pick(&o.prefix)?;
    let mut a = Attached::waiting(&prefix)?;
    let until = Instant::now() + Duration::from_secs_f64(o.wait_s);
    loop {
        if let Some(h) = a.latest() {
            if o.json {
                println!("{}", snapshot::to_json(&prefix, &h));
            } else {
                print!("{}", text::to_text(&prefix, &h));
            }
            return Ok(());
        }
        if Instant::now() > until {
            if !a.attached() {
                return Err(TopError::NotRunning(prefix));
            }
            return Err(TopError::NoHealth { prefix, wait_s: o.wait_s });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

enum Next {
    Quit,
    List,
}

fn interactive(term: &mut ratatui::DefaultTerminal, prefix: Option<String>) -> Result<(), TopError> {
    let mut prefix = prefix;
    loop {
        let p = match &prefix {
            Some(p) => p.clone(),
            None => match choose(term)? {
                Some(p) => p,
                None => return Ok(()),
            },
        };
        let w = Watcher::open(&p)?;
        match watch(term, w)? {
            Next::Quit => return Ok(()),
            Next::List => prefix = None,
        }
    }
}

/// A key press: q/Esc/Ctrl-C quit, l lists, arrows and Enter move in the list.
fn key(timeout: Duration) -> Result<Option<(KeyCode, KeyModifiers)>, TopError> {
    if !event::poll(timeout)? {
        return Ok(None);
    }
    match event::read()? {
        Event::Key(k) if k.kind == KeyEventKind::Press => Ok(Some((k.code, k.modifiers))),
        _ => Ok(None),
    }
}

fn quits(k: &(KeyCode, KeyModifiers)) -> bool {
    matches!(k.0, KeyCode::Char('q') | KeyCode::Esc)
        || (k.0 == KeyCode::Char('c') && k.1.contains(KeyModifiers::CONTROL))
}

/// One attached monitor's state between frames: what `watch` draws, on a terminal or
/// headless ([`observe`]).
struct Watcher<'a> {
    prefix: &'a str,
    /// The newest health message, if one came (iceoryx2 or Zenoh).
    latest: Box<dyn FnMut() -> Option<smiarc_contract::health::StackHealth> + 'a>,
    hist: History,
    last: Option<smiarc_contract::health::StackHealth>,
    last_at: Option<Instant>,
    /// Health messages received.
    received: u64,
}

impl<'a> Watcher<'a> {
    /// A watcher of `prefix`, attached at once if a stack runs there, else once one does.
    fn open(prefix: &'a str) -> Result<Self, TopError> {
        let mut a = Attached::waiting(prefix)?;
        Ok(Self::with_source(prefix, Box::new(move || a.latest())))
    }

    fn with_source(
        prefix: &'a str,
        latest: Box<dyn FnMut() -> Option<smiarc_contract::health::StackHealth> + 'a>,
    ) -> Self {
        Watcher { prefix, latest, hist: History::default(), last: None, last_at: None, received: 0 }
    }

    /// Reads what arrived and draws one screen.
    fn frame<B: ratatui::backend::Backend>(&mut self, term: &mut ratatui::Terminal<B>) -> Result<(), TopError> {
        if let Some(h) = (self.latest)() {
            self.hist.push(&h);
            self.last = Some(h);
            self.last_at = Some(Instant::now());
            self.received += 1;
        }
        let scene = view::Scene {
            prefix: self.prefix,
            health: self.last.as_ref(),
            history: &self.hist,
            silent_s: self.last_at.map(|t| t.elapsed().as_secs_f64()),
        };
        term.draw(|f| view::draw(f, &scene))?;
        Ok(())
    }
}

/// The screen refresh: a frame, then up to this long for a key.
const REFRESH: Duration = Duration::from_millis(100);

fn watch(term: &mut ratatui::DefaultTerminal, mut w: Watcher) -> Result<Next, TopError> {
    loop {
        w.frame(term)?;
        if let Some(k) = key(REFRESH)? {
            if quits(&k) {
                return Ok(Next::Quit);
            }
            if k.0 == KeyCode::Char('l') {
                return Ok(Next::List);
            }
        }
    }
}

/// `top` attached to `prefix` without a terminal: the same reading and drawing, into
/// `term` (e.g. a `TestBackend`), one frame per refresh, while `go()` says so. Returns
/// the health messages received. For benchmarks of the loop with a monitor attached.
pub fn observe<B: ratatui::backend::Backend>(
    term: &mut ratatui::Terminal<B>,
    prefix: &str,
    mut go: impl FnMut() -> bool,
) -> Result<u64, TopError> {
    let mut a = Attached::open(prefix)?;
    let mut w = Watcher::with_source(prefix, Box::new(move || a.latest()));
    while go() {
        w.frame(term)?;
        std::thread::sleep(REFRESH);
    }
    Ok(w.received)
}

/// The list of running stacks; Enter picks one (None: quit).
fn choose(term: &mut ratatui::DefaultTerminal) -> Result<Option<String>, TopError> {
    let mut state = ListState::default().with_selected(Some(0));
    let mut found: Vec<String> = vec![];
    let mut refreshed = Instant::now() - Duration::from_secs(10);
    loop {
        if refreshed.elapsed() > Duration::from_secs(1) {
            found = stacks();
            refreshed = Instant::now();
        }
        let title = if found.is_empty() {
            " no running stack yet (q quits) "
        } else {
            " running stacks: ↑ ↓ Enter (q quits) "
        };
        let items: Vec<String> = found.clone();
        term.draw(|f| {
            let list =
                List::new(items).block(Block::default().borders(Borders::ALL).title(title)).highlight_symbol("▶ ");
            f.render_stateful_widget(list, f.area(), &mut state);
        })?;
        let Some(k) = key(Duration::from_millis(200))? else { continue };
        match k.0 {
            _ if quits(&k) => return Ok(None),
            KeyCode::Down => state.select_next(),
            KeyCode::Up => state.select_previous(),
            KeyCode::Enter => {
                if let Some(p) = state.selected().and_then(|i| found.get(i)) {
                    return Ok(Some(p.clone()));
                }
            }
            _ => {}
        }
    }
}

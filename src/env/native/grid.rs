//! Grid worlds with a known model: `FrozenLake-v1`, `FrozenLake8x8-v1` and `CliffWalking-v1`
//! (Gymnasium 1.4's toy-text environments).
//!
//! Both are finite MDPs whose whole model is a table: for every state `s` and action `a`, the
//! list of outcomes `(probability, next state, reward, terminated)`. The table is public
//! ([`GridWorld::model`]), so planning algorithms such as value iteration can read it, and the
//! environment samples its steps from the same table, so what is planned is what is played.
//!
//! | id                 | grid  | actions (0, 1, 2, 3)     | reward                             | time limit |
//! |--------------------|-------|--------------------------|------------------------------------|-----------:|
//! | `FrozenLake-v1`    | 4 x 4 | left, down, right, up    | 1 on reaching G, else 0            | 100        |
//! | `FrozenLake8x8-v1` | 8 x 8 | left, down, right, up    | 1 on reaching G, else 0            | 200        |
//! | `CliffWalking-v1`  | 4 x 12| up, right, down, left    | -1 a step, -100 for the cliff      | none       |
//!
//! On a slippery lake (the default) the agent moves in the intended direction with probability
//! 1/3 and in each of the two perpendicular directions with probability 1/3; a hole (H) or the
//! goal (G) ends the episode. On the cliff, stepping into a cliff cell costs -100 and puts the
//! agent back on the start without ending the episode; only the goal ends it.
//!
//! The observation is the state's index `row * ncol + col`, as one number (Gymnasium's
//! `Discrete(n)` observation).

use rand::Rng as _;
use rand_chacha::ChaCha8Rng;

use super::{discrete_action, Dynamics};
use crate::env::{Action, EnvError, EnvResult, Space};

/// One possible result of taking an action in a state.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    pub prob: f64,
    pub next: usize,
    pub reward: f64,
    pub terminated: bool,
}

/// A finite MDP's model: `p[s][a]` lists the outcomes of action `a` in state `s` (their
/// probabilities sum to 1), and `initial[s]` is the probability of starting in `s`.
#[derive(Clone, Debug, PartialEq)]
pub struct TabularModel {
    pub n_states: usize,
    pub n_actions: usize,
    pub p: Vec<Vec<Vec<Outcome>>>,
    pub initial: Vec<f64>,
}

impl TabularModel {
    /// Draw an index from `probs` (which sum to 1) with one uniform number, the way Gymnasium's
    /// `categorical_sample` does: the first index whose running sum exceeds it.
    fn sample(probs: impl Iterator<Item = f64>, rng: &mut ChaCha8Rng) -> usize {
        let u: f64 = rng.random();
        let mut total = 0.0;
        let mut last = 0;
        for (i, p) in probs.enumerate() {
            total += p;
            last = i;
            if total > u {
                return i;
            }
        }
        last // rounding left the sum a hair below u: the last outcome
    }
}

/// The four moves, as (row, column) steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Move {
    Left,
    Down,
    Right,
    Up,
}

impl Move {
    fn delta(self) -> (i64, i64) {
        match self {
            Move::Left => (0, -1),
            Move::Down => (1, 0),
            Move::Right => (0, 1),
            Move::Up => (-1, 0),
        }
    }

    fn arrow(self) -> &'static str {
        match self {
            Move::Left => "←",
            Move::Down => "↓",
            Move::Right => "→",
            Move::Up => "↑",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Move::Left => "left",
            Move::Down => "down",
            Move::Right => "right",
            Move::Up => "up",
        }
    }
}

/// Which of the two worlds, with what it needs to draw itself.
#[derive(Clone, Debug)]
enum Kind {
    /// The lake's map, one string of S, F, H, G per row.
    Lake {
        desc: Vec<Vec<u8>>,
    },
    Cliff,
}

/// A grid world: its model, its current state, and how its actions are numbered.
#[derive(Clone, Debug)]
pub struct GridWorld {
    id: &'static str,
    kind: Kind,
    nrow: usize,
    ncol: usize,
    /// Action index -> move (the two worlds number their actions differently).
    moves: [Move; 4],
    model: TabularModel,
    time_limit: Option<usize>,
    obs_space: Space,
    act_space: Space,
    s: usize,
    last_action: Option<usize>,
}

/// The 4 x 4 lake of `FrozenLake-v1`.
pub const LAKE_4X4: [&str; 4] = ["SFFF", "FHFH", "FFFH", "HFFG"];

/// The 8 x 8 lake of `FrozenLake8x8-v1`.
pub const LAKE_8X8: [&str; 8] = [
    "SFFFFFFF", "FFFFFFFF", "FFFHFFFF", "FFFFFHFF", "FFFHFFFF", "FHHFFFHF", "FHFFHFHF", "FFFHFFFG",
];

impl GridWorld {
    /// `FrozenLake-v1` on `desc` (rows of S start, F frozen, H hole, G goal), slippery or not.
    /// A map must be rectangular, use only those letters, and have at least one S.
    pub fn frozen_lake(
        id: &'static str,
        desc: &[&str],
        is_slippery: bool,
        time_limit: usize,
    ) -> EnvResult<GridWorld> {
        let rows: Vec<Vec<u8>> = desc.iter().map(|r| r.as_bytes().to_vec()).collect();
        let bad = |msg: String| EnvError::Backend(format!("{id}: bad map: {msg}"));
        let nrow = rows.len();
        let ncol = rows.first().map_or(0, Vec::len);
        if nrow == 0 || ncol == 0 {
            return Err(bad("it has no cells".into()));
        }
        if let Some(r) = rows.iter().position(|r| r.len() != ncol) {
            return Err(bad(format!(
                "row {r} has {} cells, row 0 has {ncol}; every row needs the same length",
                rows[r].len()
            )));
        }
        if let Some(c) = rows.iter().flatten().find(|c| !b"SFHG".contains(c)) {
            return Err(bad(format!(
                "'{}' is not a tile; use S (start), F (frozen), H (hole), G (goal)",
                *c as char
            )));
        }
        let starts = rows.iter().flatten().filter(|c| **c == b'S').count();
        if starts == 0 {
            return Err(bad("it has no start tile S".into()));
        }
        let moves = [Move::Left, Move::Down, Move::Right, Move::Up];
        let n_states = nrow * ncol;
        let tile = |s: usize| rows[s / ncol][s % ncol];
        let mut p = Vec::with_capacity(n_states);
        for s in 0..n_states {
            let mut per_action = Vec::with_capacity(4);
            for a in 0..4 {
                let outcomes = if b"GH".contains(&tile(s)) {
                    // The episode has ended here; Gymnasium's table keeps the agent in place.
                    vec![Outcome {
                        prob: 1.0,
                        next: s,
                        reward: 0.0,
                        terminated: true,
                    }]
                } else {
                    // Slippery: the intended move, and the ones a quarter turn either side
                    // (in action numbers, a - 1 and a + 1, wrapping), in that order.
                    let tried: Vec<(usize, f64)> = if is_slippery {
                        vec![
                            ((a + 3) % 4, 1.0 / 3.0),
                            (a, 1.0 / 3.0),
                            ((a + 1) % 4, 1.0 / 3.0),
                        ]
                    } else {
                        vec![(a, 1.0)]
                    };
                    tried
                        .into_iter()
                        .map(|(b, prob)| {
                            let next = step_in_grid(s, moves[b], nrow, ncol);
                            Outcome {
                                prob,
                                next,
                                reward: if tile(next) == b'G' { 1.0 } else { 0.0 },
                                terminated: b"GH".contains(&tile(next)),
                            }
                        })
                        .collect()
                };
                per_action.push(outcomes);
            }
            p.push(per_action);
        }
        let initial = (0..n_states)
            .map(|s| {
                if tile(s) == b'S' {
                    1.0 / starts as f64
                } else {
                    0.0
                }
            })
            .collect();
        Ok(GridWorld::new(
            id,
            Kind::Lake { desc: rows },
            (nrow, ncol),
            moves,
            TabularModel {
                n_states,
                n_actions: 4,
                p,
                initial,
            },
            Some(time_limit),
        ))
    }

    /// `CliffWalking-v1`: 4 rows by 12 columns, start at the bottom left, goal at the bottom
    /// right, the cells between them a cliff. No time limit (Gymnasium registers none).
    pub fn cliff_walking() -> GridWorld {
        let (nrow, ncol) = (4, 12);
        let moves = [Move::Up, Move::Right, Move::Down, Move::Left];
        let start = 3 * ncol;
        let goal = 3 * ncol + ncol - 1;
        let is_cliff = |s: usize| s / ncol == 3 && (1..ncol - 1).contains(&(s % ncol));
        let n_states = nrow * ncol;
        let p = (0..n_states)
            .map(|s| {
                (0..4)
                    .map(|a| {
                        let next = step_in_grid(s, moves[a], nrow, ncol);
                        vec![if is_cliff(next) {
                            Outcome {
                                prob: 1.0,
                                next: start,
                                reward: -100.0,
                                terminated: false,
                            }
                        } else {
                            Outcome {
                                prob: 1.0,
                                next,
                                reward: -1.0,
                                terminated: next == goal,
                            }
                        }]
                    })
                    .collect()
            })
            .collect();
        let mut initial = vec![0.0; n_states];
        initial[start] = 1.0;
        GridWorld::new(
            "CliffWalking-v1",
            Kind::Cliff,
            (nrow, ncol),
            moves,
            TabularModel {
                n_states,
                n_actions: 4,
                p,
                initial,
            },
            None,
        )
    }

    fn new(
        id: &'static str,
        kind: Kind,
        (nrow, ncol): (usize, usize),
        moves: [Move; 4],
        model: TabularModel,
        time_limit: Option<usize>,
    ) -> GridWorld {
        let start = model.initial.iter().position(|p| *p > 0.0).unwrap_or(0);
        GridWorld {
            id,
            kind,
            nrow,
            ncol,
            moves,
            obs_space: Space::Discrete(model.n_states),
            act_space: Space::Discrete(4),
            model,
            time_limit,
            s: start,
            last_action: None,
        }
    }

    /// The MDP's whole model (Gymnasium's `env.unwrapped.P` and initial-state distribution).
    pub fn model(&self) -> &TabularModel {
        &self.model
    }

    /// Rows and columns of the grid; state `s` is at row `s / ncol`, column `s % ncol`.
    pub fn shape(&self) -> (usize, usize) {
        (self.nrow, self.ncol)
    }

    /// The tile letter of each state: S, F, H, G on the lake; S, C (cliff), G and `.` on the
    /// cliff walk.
    pub fn tiles(&self) -> Vec<char> {
        (0..self.model.n_states)
            .map(|s| match &self.kind {
                Kind::Lake { desc } => desc[s / self.ncol][s % self.ncol] as char,
                Kind::Cliff => {
                    let (r, c) = (s / self.ncol, s % self.ncol);
                    match (r, c) {
                        (3, 0) => 'S',
                        (3, c) if c == self.ncol - 1 => 'G',
                        (3, _) => 'C',
                        _ => '.',
                    }
                }
            })
            .collect()
    }

    /// The arrow of each action, in this world's numbering (`["←","↓","→","↑"]` on the lake,
    /// `["↑","→","↓","←"]` on the cliff).
    pub fn arrows(&self) -> [&'static str; 4] {
        self.moves.map(Move::arrow)
    }

    /// The map as one string of R*C letters, as the value map writes it: S start, F frozen or
    /// free, H hole, G goal, C cliff.
    pub fn cells(&self) -> String {
        self.tiles()
            .into_iter()
            .map(|t| if t == '.' { 'F' } else { t })
            .collect()
    }

    /// Whether the episode is over in state `s` (a hole or the goal; the cliff walk's goal).
    pub fn is_terminal(&self, s: usize) -> bool {
        matches!(self.tiles().get(s), Some('H' | 'G'))
    }

    /// The current state (the cell's index).
    pub fn current_state(&self) -> usize {
        self.s
    }

    /// The name of action `a` ("left", "down", ...), in this world's numbering.
    pub fn action_name(&self, a: usize) -> &'static str {
        self.moves.get(a).map_or("?", |m| m.name())
    }
}

/// The state reached from `s` by `m`, staying put at the edges.
fn step_in_grid(s: usize, m: Move, nrow: usize, ncol: usize) -> usize {
    let (r, c) = ((s / ncol) as i64, (s % ncol) as i64);
    let (dr, dc) = m.delta();
    let r = (r + dr).clamp(0, nrow as i64 - 1) as usize;
    let c = (c + dc).clamp(0, ncol as i64 - 1) as usize;
    r * ncol + c
}

impl Dynamics for GridWorld {
    fn id(&self) -> &'static str {
        self.id
    }

    fn as_grid(&self) -> Option<&GridWorld> {
        Some(self)
    }

    fn observation_space(&self) -> &Space {
        &self.obs_space
    }

    fn action_space(&self) -> &Space {
        &self.act_space
    }

    fn max_episode_steps(&self) -> usize {
        self.time_limit.unwrap_or(usize::MAX)
    }

    fn has_time_limit(&self) -> bool {
        self.time_limit.is_some()
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) {
        self.s = TabularModel::sample(self.model.initial.iter().copied(), rng);
        self.last_action = None;
    }

    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)> {
        // A slippery step needs the environment's generator, which `TimeLimit` passes to
        // `step_with`; without one only deterministic tables can be stepped.
        let a = discrete_action(self.id, 4, action)?;
        let outcomes = &self.model.p[self.s][a];
        if outcomes.len() != 1 {
            return Err(EnvError::Backend(format!(
                "{}: a slippery step needs the environment's random generator: step it through TimeLimit (env::make)",
                self.id
            )));
        }
        let o = outcomes[0];
        self.s = o.next;
        self.last_action = Some(a);
        Ok((o.reward, o.terminated))
    }

    fn step_with(&mut self, action: &Action, rng: &mut ChaCha8Rng) -> EnvResult<(f64, bool)> {
        let a = discrete_action(self.id, 4, action)?;
        let outcomes = &self.model.p[self.s][a];
        let i = if outcomes.len() == 1 {
            0
        } else {
            TabularModel::sample(outcomes.iter().map(|o| o.prob), rng)
        };
        let o = outcomes[i];
        self.s = o.next;
        self.last_action = Some(a);
        Ok((o.reward, o.terminated))
    }

    fn observe(&self) -> Vec<f32> {
        vec![self.s as f32]
    }

    fn state(&self) -> Vec<f64> {
        vec![self.s as f64]
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        let [s] = state else {
            return Err(EnvError::Backend(format!(
                "{}: the state is one number (the cell's index), got {} numbers",
                self.id,
                state.len()
            )));
        };
        if !(s.fract() == 0.0 && *s >= 0.0 && (*s as usize) < self.model.n_states) {
            return Err(EnvError::Backend(format!(
                "{}: state {s} is not a cell index in 0..{}",
                self.id, self.model.n_states
            )));
        }
        self.s = *s as usize;
        Ok(())
    }

    /// The grid, one text row per grid row, the agent's cell in brackets; for example
    /// `[S] F  F  F` at the start of the 4 x 4 lake.
    fn render_text(&self) -> String {
        let tiles = self.tiles();
        let mut out = format!(
            "{}  state {} (row {}, column {}){}\n",
            self.id,
            self.s,
            self.s / self.ncol,
            self.s % self.ncol,
            match self.last_action {
                Some(a) => format!("  last action: {}", self.action_name(a)),
                None => String::new(),
            }
        );
        for r in 0..self.nrow {
            let row: Vec<String> = (0..self.ncol)
                .map(|c| {
                    let s = r * self.ncol + c;
                    if s == self.s {
                        format!("[{}]", tiles[s])
                    } else {
                        format!(" {} ", tiles[s])
                    }
                })
                .collect();
            out.push_str(row.join("").trim_end());
            out.push('\n');
        }
        out.push_str(match self.kind {
            Kind::Lake { .. } => "S start  F frozen  H hole  G goal",
            Kind::Cliff => "S start  C cliff (-100, back to S)  G goal",
        });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng as _;

    fn lake() -> GridWorld {
        GridWorld::frozen_lake("FrozenLake-v1", &LAKE_4X4, true, 100).unwrap()
    }

    #[test]
    fn every_row_of_the_tables_is_a_distribution() {
        for world in [
            lake(),
            GridWorld::frozen_lake("FrozenLake8x8-v1", &LAKE_8X8, true, 200).unwrap(),
            GridWorld::frozen_lake("FrozenLake-v1", &LAKE_4X4, false, 100).unwrap(),
            GridWorld::cliff_walking(),
        ] {
            let m = world.model();
            assert_eq!(m.p.len(), m.n_states);
            for (s, per_action) in m.p.iter().enumerate() {
                assert_eq!(per_action.len(), 4);
                for outcomes in per_action {
                    let total: f64 = outcomes.iter().map(|o| o.prob).sum();
                    assert!((total - 1.0).abs() < 1e-12, "{} s={s}", world.id);
                    assert!(outcomes.iter().all(|o| o.next < m.n_states));
                }
            }
            assert!((m.initial.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_slippery_lake_moves_a_quarter_turn_either_side() {
        // From the start (0), "down" (1) tries left (stay at 0), down (4) and right (1).
        let m = lake().model().clone();
        let nexts: Vec<usize> = m.p[0][1].iter().map(|o| o.next).collect();
        assert_eq!(nexts, vec![0, 4, 1]);
        // Into the hole at 5 from 1 by "down": terminated, no reward.
        let o = m.p[1][1][1];
        assert_eq!((o.next, o.reward, o.terminated), (5, 0.0, true));
        // Reaching the goal from 14 by "right" pays 1 and ends.
        let o = m.p[14][2][1];
        assert_eq!((o.next, o.reward, o.terminated), (15, 1.0, true));
    }

    #[test]
    fn the_cliff_sends_the_agent_back_to_the_start() {
        let mut w = GridWorld::cliff_walking();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        w.reset(&mut rng);
        assert_eq!(w.observe(), vec![36.0]);
        // right (1) from the start: into the cliff.
        assert_eq!(w.step(&Action::Discrete(1)).unwrap(), (-100.0, false));
        assert_eq!(w.observe(), vec![36.0]);
        // up, 11 x right, down: the safe path along row 2 to the goal.
        let mut total = 0.0;
        let mut done = false;
        for a in std::iter::once(0)
            .chain(std::iter::repeat_n(1, 11))
            .chain([2])
        {
            let (r, t) = w.step(&Action::Discrete(a)).unwrap();
            total += r;
            done = t;
        }
        assert!(done);
        assert_eq!(total, -13.0);
        assert_eq!(w.observe(), vec![47.0]);
        assert!(!w.has_time_limit());
    }

    #[test]
    fn slippery_steps_follow_the_table_frequencies() {
        let mut w = lake();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut counts = [0usize; 16];
        for _ in 0..30_000 {
            w.set_state(&[0.0]).unwrap();
            w.step_with(&Action::Discrete(1), &mut rng).unwrap();
            counts[w.s] += 1;
        }
        for s in [0, 4, 1] {
            let f = counts[s] as f64 / 30_000.0;
            assert!((f - 1.0 / 3.0).abs() < 0.02, "state {s}: {f}");
        }
    }

    #[test]
    fn bad_maps_are_named() {
        let err = |d: &[&str]| {
            GridWorld::frozen_lake("FrozenLake-v1", d, true, 100)
                .err()
                .unwrap()
                .to_string()
        };
        assert!(err(&["SFF", "FG"]).contains("same length"));
        assert!(err(&["SFX"]).contains("'X' is not a tile"));
        assert!(err(&["FFG"]).contains("no start tile"));
        assert!(err(&[]).contains("no cells"));
    }

    #[test]
    fn the_text_shows_the_agent_and_the_tiles() {
        let mut w = lake();
        w.reset(&mut ChaCha8Rng::seed_from_u64(0));
        let text = w.render_text();
        assert!(text.contains("[S] F  F  F"), "{text}");
        assert!(text.contains(" H  F  F  G"), "{text}");
        let mut c = GridWorld::cliff_walking();
        c.reset(&mut ChaCha8Rng::seed_from_u64(0));
        let text = c.render_text();
        assert!(text.contains("[S] C  C"), "{text}");
        assert!(text.contains(" C  C  G\n"), "{text}");
    }
}

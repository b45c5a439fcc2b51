// Robot colours (one per robot name, the same in the arena, the tables and the plots) and
// robot geometry (half wheel distance l, wheel radius r).

// Distinct, readable on white and on a projector; red is left to the E-STOP.
const PALETTE = [
  '#1f6fd1', // blue
  '#e8710a', // orange
  '#188038', // green
  '#8e44ad', // purple
  '#0097a7', // teal
  '#8d6e63', // brown
  '#d81b8a', // magenta
  '#9e9d24', // olive
  '#455a64', // slate
  '#c62828', // dark red
];

const by_name = new Map();

/**
 * The colour of a robot. A name ending in a number N (a1, robot3) takes palette entry N-1,
 * so that a fleet a1..a4 always gets the same four colours; other names are hashed.
 */
export function robot_color(name) {
  const key = String(name);
  let c = by_name.get(key);
  if (c) return c;
  const m = /(\d+)$/.exec(key);
  let index;
  if (m) {
    index = (Math.max(1, parseInt(m[1], 10)) - 1) % PALETTE.length;
  } else {
    let hash = 0;
    for (const ch of key) hash = (hash * 31 + ch.codePointAt(0)) >>> 0;
    index = hash % PALETTE.length;
  }
  c = PALETTE[index];
  by_name.set(key, c);
  return c;
}

/** Built-in robots of the scenario format (Table I of the paper): l, r [m]. */
export const BUILTIN_ROBOTS = {
  agent1: { l: 0.23, r: 0.101 },
  agent2: { l: 0.203, r: 0.10 },
};

/** Used when nothing better is known. */
export const DEFAULT_GEOMETRY = { l: 0.2, r: 0.1 };

/**
 * Geometry {l, r} of each agent of a scenario: from its `robots` definitions or the
 * built-ins. Returns a Map agent id → {l, r}.
 */
export function scenario_geometry(scenario) {
  const out = new Map();
  if (!scenario || !Array.isArray(scenario.agents)) return out;
  const defs = (scenario.robots && typeof scenario.robots === 'object') ? scenario.robots : {};
  for (const a of scenario.agents) {
    if (!a || typeof a.id !== 'string') continue;
    const d = defs[a.robot] || BUILTIN_ROBOTS[a.robot];
    if (d && d.l > 0 && d.r > 0) out.set(a.id, { l: d.l, r: d.r });
  }
  return out;
}

// The console's shared state: the mission in the editor, the plan preview and the followed run.
export const state = {
  base: null,            // last loaded mission (keeps unknown keys)
  missionId: null,
  templatesFor: undefined,
  dirty: false,
  polygonLayer: null,
  previewSeq: 0,
  previewTimer: null,
  lastPlan: null,
  followId: null,        // run followed by the run panel
  finalRun: null,        // record of the followed run once it ended
  live: null,            // latest websocket state
  modes: [],             // [{t, mode}] of the followed run
  tNow: 0,
  seenEvents: new Set(),
  track: [],
  lastFinalFetch: 0,
  ws: null,
  wsOpen: false,
  wsRetry: 500,
  everLive: false,       // a state message has arrived since the page opened
  health: null,          // latest GET /api/health
  tokenOk: false,        // the server accepts the token in the field as the operator's (commands)
  role: null,            // the token's role: 'operator', 'viewer' (read-only) or null (none, or rejected)
  readsNeedToken: false, // the server is off loopback: every read needs the session
  runs: [],              // GET /api/runs (oldest first)
  restoring: false,      // the last run and its mission are being restored
};

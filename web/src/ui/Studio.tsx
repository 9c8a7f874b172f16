import { useCallback, useEffect, useMemo, useRef, useState, useSyncExternalStore } from 'react';
import { LIMITS } from '../core/limits';
import { featuresToJoints } from '../core/features';
import type { GenBackend, TimelineSpec } from '../gen/types';
import { exportBvh } from '../io/bvhExport';
import { BvhImportError, importBvh, type ImportedBvh } from '../io/bvhImport';
import { exportGlb } from '../io/glbExport';
import type { StudioData } from '../io/takes';
import { clipToJson } from '../share/clipJson';
import { decodeSpec, encodeSpec, isShareFragment } from '../share/codec';
import { clipIdFromPath, createShortLink, fetchStoredClip } from '../share/shortLink';
import { timelineProblems } from '../timeline/problems';
import { readReference, seamReadouts, type SeamReadout } from '../timeline/seamMetrics';
import type { GenerationSession } from '../timeline/session';
import type { TimelineStore } from '../timeline/store';
import {
  addBlock,
  blockFrames,
  canAdd,
  deleteBlock,
  duplicateBlock,
  EMPTY_TIMELINE,
  firstChangedBlock,
  fromSpec,
  moveBlock,
  randomSeed,
  resetDuration,
  setDuration,
  setMode,
  setPrompt,
  setSeed,
  toSpec,
  type Spec,
} from '../timeline/timeline';
import { installTestHook } from '../testHook';
import { analyzeTrack } from '../music/analyzeTrack';
import { barLines, cutOnBars, danceStyles, danceTimeline } from '../music/danceBlocks';
import { installMusicTestHook } from '../music/testHook';
import { decodeForPlayback, type BufferPlayer } from '../music/trackPlayer';
import { hasBeat, trackFromAnalysis, trackFromSpecMusic, withTempo, type Track } from '../music/track';
import type { Viewer } from '../viewer/Viewer';
import { GenerationBar } from './GenerationBar';
import { download } from './download';
import { MusicTrack } from './MusicTrack';
import { PlaybackControls } from './PlaybackControls';
import { ShareExportBar, type ImportState, type ShareState } from './ShareExportBar';
import { TakePicker } from './TakePicker';
import { TimelinePanel } from './TimelinePanel';
import { TimelineStrip } from './TimelineStrip';
import { useDurationSuggestions } from './useDurationSuggestions';
import { useKeyboardShortcuts } from './useKeyboardShortcuts';
import { usePlayingBlock } from './usePlayingBlock';
import { ViewerCanvas } from './ViewerCanvas';
import type { VocabularyInfo } from '../vocab/feedback';
import { blockFeedback } from './PromptFeedback';
import { usePromptFeedback } from './usePromptFeedback';
import { Suggestions } from './Suggestions';
import { VocabularyPanel } from './VocabularyPanel';

interface Props {
  data: StudioData;
  store: TimelineStore;
  session: GenerationSession;
  /** Said once at start (a saved timeline that could not be read). */
  startMessage: string | null;
}

/** What the view shows: the generated timeline, an imported take, or a corpus take by id. */
type Source = { kind: 'generated' } | { kind: 'imported' } | { kind: 'take'; id: string };

interface Strip {
  readonly segments: { prompt: string; start: number; end: number }[];
  readonly frames: number;
}

/** A validated spec as the generator's type: its modes are limits.json's, which are the generator's. */
function asTimelineSpec(spec: Spec): TimelineSpec {
  return spec as TimelineSpec;
}

function stripOf(spec: Spec, fps: number): Strip {
  const frames = blockFrames(spec, fps);
  let start = 0;
  const segments = spec.blocks.map((b, i) => {
    const s = { prompt: b.prompt, start, end: start + frames[i] };
    start += frames[i];
    return s;
  });
  return { segments, frames: start };
}

function errorText(e: unknown): string {
  return e instanceof Error ? e.message : String(e);
}

const NO_SHARE: ShareState = { link: null, shortLink: null, message: null, busy: false };

/** The spec with the track's `music` when there is one (a spec without it is exactly today's). */
function withMusic(spec: Spec, track: Track | null): Spec {
  return track?.music ? { ...spec, music: track.music } : spec;
}

const RE_ATTACH =
  'This link carries the beats of its track, not the audio: Upload music with the same track to hear it.';

/** The loaded studio: the view and its transport, the timeline, generation, share and export. */
export function Studio({ data, store, session, startMessage }: Props) {
  const { skeleton, takes } = data;
  const { timeline, canUndo, canRedo } = useSyncExternalStore(store.subscribe, store.getSnapshot);
  const run = useSyncExternalStore(session.subscribe, session.getSnapshot);
  const [viewer, setViewer] = useState<Viewer | null>(null);
  const [viewError, setViewError] = useState<string | null>(null);
  const [source, setSource] = useState<Source>({ kind: 'take', id: takes[0].id });
  const [strip, setStrip] = useState<Strip | null>(null);
  const [readouts, setReadouts] = useState<SeamReadout[] | null>(null);
  const [message, setMessage] = useState<string | null>(startMessage);
  const [share, setShare] = useState<ShareState>(NO_SHARE);
  const [imported, setImported] = useState<ImportedBvh | null>(null);
  const [importState, setImportState] = useState<ImportState>({ summary: null, error: null });
  const [track, setTrack] = useState<Track | null>(null);
  const [musicMessage, setMusicMessage] = useState<string | null>(null);
  const [musicBusy, setMusicBusy] = useState(false);
  // The listeners below read these when a clip or a link arrives, after the render that set them.
  const sourceRef = useRef(source);
  useEffect(() => {
    sourceRef.current = source;
  }, [source]);

  const info = run.model.state === 'ready' ? run.model.info : null;
  const version = info?.version ?? null;
  const fps = info?.fps ?? skeleton.fps;
  const problems = useMemo(() => timelineProblems(timeline, version ?? ''), [timeline, version]);
  // The joints GMD's foot-skating ratio watches.
  const feet = useMemo(() => ['l_foot', 'r_foot'].map((n) => skeleton.names.indexOf(n)), [skeleton]);
  const reference = useMemo(() => readReference(info?.manifest ?? null), [info]);
  const spec = useMemo(
    () => (version === null ? null : withMusic(toSpec(timeline, version), track)),
    [timeline, version, track],
  );
  const stale = run.clip !== null && spec !== null && firstChangedBlock(run.clip.spec, spec) !== null;

  useDurationSuggestions(timeline, store, session, info !== null);

  useEffect(() => {
    void session.load();
  }, [session]);

  // The corpus take or the imported take in the view; the generated clip arrives through onClip.
  const take = source.kind === 'take' ? (takes.find((t) => t.id === source.id) ?? takes[0]) : null;
  useEffect(() => {
    if (viewer === null) return;
    if (take !== null)
      viewer.setMotion(featuresToJoints(take.features, take.nFrames, skeleton), take.nFrames, take.fps);
    else if (source.kind === 'imported' && imported !== null)
      viewer.setMotion(imported.joints, imported.frames, imported.fps);
    else if (source.kind === 'generated' && run.clip !== null)
      viewer.setMotion(run.clip.joints, run.clip.frames, run.clip.fps);
    // run.clip is read only when switching source, not on every new clip (onClip does that).
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [viewer, take, source.kind, imported, skeleton]);

  // Before the viewer's own listener below, so that it sees each segment before the view does.
  useEffect(
    () => (viewer === null ? undefined : installTestHook(viewer, store, session, skeleton)),
    [viewer, store, session, skeleton],
  );
  const player = useRef<BufferPlayer | null>(null);
  const onPlayer = useCallback((p: BufferPlayer | null) => {
    player.current = p;
  }, []);
  useEffect(
    () => (viewer === null ? undefined : installMusicTestHook(viewer, () => player.current)),
    [viewer],
  );

  // Streamed segments and finished clips go straight to the viewer.
  useEffect(() => {
    if (viewer === null) return;
    return session.onClip(({ clip, fresh, complete }) => {
      if (sourceRef.current.kind !== 'generated') return;
      if (fresh) {
        viewer.setMotion(clip.joints, clip.frames, clip.fps);
        viewer.playhead.play();
      } else {
        viewer.updateMotion(clip.joints, clip.frames);
      }
      if (complete) {
        const seams = clip.segments.slice(1).map((s) => s.start);
        setReadouts(
          seamReadouts(
            { joints: clip.joints, frames: clip.frames, nJoints: skeleton.nJoints },
            seams,
            feet,
            clip.fps,
          ),
        );
        if (clip.segments.length > 0) setStrip({ segments: clip.segments, frames: clip.frames });
      }
    });
  }, [viewer, session, skeleton, feet]);

  useKeyboardShortcuts(viewer?.playhead ?? null, store);

  // What the model knows (issue 8): per-block prompt feedback and the vocabulary card, both from the worker.
  const feedback = usePromptFeedback(timeline, session, info !== null);
  const [vocabulary, setVocabulary] = useState<VocabularyInfo | null | undefined>(undefined);
  useEffect(() => {
    if (info === null) return;
    let live = true;
    session.vocabulary().then(
      (v) => live && setVocabulary(v),
      () => live && setVocabulary(null),
    );
    return () => {
      live = false;
    };
  }, [session, info]);
  const playingBlock = usePlayingBlock(
    source.kind === 'generated' ? (viewer?.playhead ?? null) : null,
    strip?.segments ?? null,
  );

  const generate = useCallback(
    (next: Spec | null = spec): void => {
      if (next === null || !timelineProblems(fromSpec(next), next.model).ok) return;
      setSource({ kind: 'generated' });
      sourceRef.current = { kind: 'generated' };
      setStrip(stripOf(next, fps));
      setReadouts(null);
      setShare(NO_SHARE);
      void session.generate(asTimelineSpec(next), imported?.features ?? null);
    },
    [spec, fps, session, imported],
  );

  const generateRef = useRef(generate);
  useEffect(() => {
    generateRef.current = generate;
  }, [generate]);

  // A link opened at start: a share fragment or a /c/<id> short link. Read once; the address bar
  // then goes back to the plain studio, so a reload shows the user's (possibly edited) timeline.
  const linkRead = useRef(false);
  useEffect(() => {
    if (linkRead.current) return;
    linkRead.current = true;
    // A linked spec's track: its beats and bars are shown; its audio must be uploaded again.
    const openMusic = (linked: Spec): void => {
      const music = linked.music;
      setTrack(music ? trackFromSpecMusic(music) : null);
      setMusicMessage(music ? RE_ATTACH : null);
    };
    const fragment = window.location.hash.slice(1);
    const clipId = clipIdFromPath(window.location.pathname);
    if (fragment === '' && clipId === null) return;
    window.history.replaceState(null, '', '/');
    if (fragment !== '' && isShareFragment(fragment)) {
      void decodeSpec(fragment).then((decoded) => {
        if (!decoded.ok) {
          store.replace(EMPTY_TIMELINE);
          setMessage(`${decoded.message} Undo brings back your previous timeline.`);
          return;
        }
        store.replace(fromSpec(decoded.spec));
        openMusic(decoded.spec);
        // Generated once the model is ready, if it is the model the link was made with.
        void session.load().then((model) => {
          if (model === null) return;
          if (decoded.spec.model !== model.version) {
            setMessage(
              `This link was made with model ${decoded.spec.model}; this studio runs ${model.version}, so the ` +
                'motion would differ. Generate makes it with this model.',
            );
            return;
          }
          generateRef.current(decoded.spec);
        });
      });
    } else if (clipId !== null) {
      void fetchStoredClip(clipId).then((stored) => {
        if (!stored.ok) {
          store.replace(EMPTY_TIMELINE);
          setMessage(`${stored.message} Undo brings back your previous timeline.`);
          return;
        }
        store.replace(fromSpec(stored.spec));
        openMusic(stored.spec);
        setSource({ kind: 'generated' });
        sourceRef.current = { kind: 'generated' };
        setStrip({ segments: stored.clip.segments, frames: stored.clip.frames });
        session.showClip(stored.clip);
      });
    }
  }, [store, session]);

  const edit = store.apply.bind(store);
  const reroll = (index: number): void => {
    edit((t) => setSeed(t, index, randomSeed(Math.random)));
    // Re-rolling is asking for another take of that block: regenerate it (and after) at once.
    if (run.clip !== null && version !== null) generate(toSpec(store.timeline, version));
  };
  const actions = {
    add: () => edit((t) => addBlock(t, { seed: randomSeed(Math.random) })),
    prompt: (i: number, text: string) =>
      edit((t) => setPrompt(t, i, text), `prompt:${timeline.blocks[i].id}`),
    duration: (i: number, s: number) =>
      edit((t) => setDuration(t, i, s), `duration:${timeline.blocks[i].id}`),
    useSuggestion: (i: number) => edit((t) => resetDuration(t, i)),
    seed: (i: number, seed: number) => edit((t) => setSeed(t, i, seed), `seed:${timeline.blocks[i].id}`),
    reroll,
    move: (from: number, to: number) => edit((t) => moveBlock(t, from, to)),
    duplicate: (i: number) => edit((t) => duplicateBlock(t, i)),
    remove: (i: number) => edit((t) => deleteBlock(t, i)),
    mode: (seam: number, mode: string) => edit((t) => setMode(t, seam, mode)),
    undo: () => store.undo(),
    redo: () => store.redo(),
  };
  // A suggested caption replaces the prompt as its own undo step (not merged into the typing before it).
  const pickCaption = (i: number, caption: string): void => edit((t) => setPrompt(t, i, caption));

  const onShare = async (): Promise<void> => {
    if (spec === null || !problems.ok) return;
    setShare({ ...NO_SHARE, busy: true });
    const encoded = await encodeSpec(spec);
    const origin = window.location.origin;
    const link = encoded.ok ? `${origin}/#${encoded.fragment}` : null;
    let shortLink: string | null = null;
    let note = encoded.ok ? null : encoded.message;
    const clip = run.clip;
    if (clip !== null && !stale) {
      const made = await createShortLink(clip, clip.spec, origin);
      if (made.ok) shortLink = made.url;
      else note = made.message;
    } else if (!encoded.ok) {
      note = `${encoded.message} Generate first: the short link stores the clip.`;
    }
    setShare({ link, shortLink, message: note, busy: false });
  };

  const onExportJson = (): void => {
    const clip = run.clip;
    if (clip !== null) download(clipToJson(clip, clip.spec), 'amd-clip.json', 'application/json');
  };

  // All three exports are of the last generated clip (what Generate made, whatever the view shows now).
  const onExportBvh = (): void => {
    const c = run.clip;
    if (c !== null) download(exportBvh(c.joints, c.frames, skeleton, c.fps), 'amd-clip.bvh', 'text/plain');
  };
  const onExportGlb = (): void => {
    const c = run.clip;
    if (c !== null)
      download(
        exportGlb(c.joints, c.frames, skeleton, c.fps) as Uint8Array<ArrayBuffer>,
        'amd-clip.glb',
        'model/gltf-binary',
      );
  };

  const onImport = async (file: File): Promise<void> => {
    try {
      const result = importBvh(await file.text(), file.name, skeleton);
      setImported(result);
      const notes = result.warnings.length > 0 ? ` (${result.warnings.join('; ')})` : '';
      setImportState({
        summary: `Block 1 continues from ${file.name}: ${result.frames} frames, ${result.naming} naming${notes}.`,
        error: null,
      });
      setSource({ kind: 'imported' });
    } catch (e) {
      const detail =
        e instanceof BvhImportError && e.missingJoints.length > 0
          ? ` Missing: ${e.missingJoints.join(', ')}.`
          : '';
      setImportState({ summary: importState.summary, error: `${file.name}: ${errorText(e)}${detail}` });
    }
  };

  // Upload music: a refusal is said next to the button and changes nothing (the track, the timeline).
  const onUpload = async (file: File): Promise<void> => {
    setMusicBusy(true);
    setMusicMessage(null);
    const result = await analyzeTrack(file);
    setMusicBusy(false);
    if (!result.ok) {
      setMusicMessage(`${file.name}: ${result.message}`);
      return;
    }
    const audio = await decodeForPlayback(await file.arrayBuffer());
    const next = trackFromAnalysis(result.analysis, audio);
    setTrack(next);
    if (!hasBeat(result.analysis)) {
      setMusicMessage(
        `${file.name}: no beat was found in this track. Give its tempo to dance on an even beat.`,
      );
    } else if (next.music === null) {
      setMusicMessage(
        `${file.name}: its beats cannot be used (tempo outside the allowed range); give its tempo.`,
      );
    }
  };
  const onTempo = (bpm: number): void => {
    if (track === null) return;
    const next = withTempo(track, bpm);
    if (typeof next === 'string') {
      setMusicMessage(next);
      return;
    }
    setTrack(next);
    setMusicMessage(null);
  };
  // One undo step: the whole timeline replaced by dance blocks on the bar lines.
  const onDance = (styles: readonly string[]): void => {
    if (track?.music == null) return;
    const a = track.analysis;
    const cut = cutOnBars(barLines(a.beatsS, a.downbeatsS), a.durationS);
    if (cut.durations.length === 0) {
      setMusicMessage(
        `The track has no whole bars that make a block of ${LIMITS.duration_s.min} to ${LIMITS.duration_s.max} s.`,
      );
      return;
    }
    store.apply(() => danceTimeline(cut, styles, Math.random));
  };
  const onRemoveMusic = (): void => {
    setTrack(null);
    setMusicMessage(null);
  };

  const onBackend = (b: GenBackend): void => session.setBackend(b);
  const onUseOther = (b: GenBackend): void => {
    session.setBackend(b);
    generate();
  };

  const caption =
    source.kind === 'take'
      ? (take?.caption ?? '')
      : source.kind === 'imported'
        ? (importState.summary ?? '')
        : playingBlock >= 0
          ? (strip?.segments[playingBlock]?.prompt ?? '')
          : '';
  const progress = run.generating || run.progress.some((p) => p < 1) ? run.progress : null;

  return (
    <main className="studio">
      <section className="stage" aria-label="Viewer">
        <div className="view">
          <ViewerCanvas skeleton={skeleton} onViewer={setViewer} onError={setViewError} />
          {viewError !== null && (
            <p className="error" role="alert">
              {viewError}
            </p>
          )}
        </div>
        <div className="under-view">
          {viewer !== null && strip !== null && source.kind === 'generated' && (
            <TimelineStrip
              playhead={viewer.playhead}
              segments={strip.segments}
              totalFrames={strip.frames}
              playingBlock={playingBlock}
            />
          )}
          {viewer !== null && <PlaybackControls playhead={viewer.playhead} />}
          <div className="row wrap">
            <TakePicker
              takes={takes}
              value={source.kind === 'take' ? source.id : source.kind}
              generated={run.clip !== null || strip !== null}
              imported={imported !== null}
              onChange={(v) =>
                setSource(v === 'generated' || v === 'imported' ? { kind: v } : { kind: 'take', id: v })
              }
            />
            <p className="caption" data-testid="caption">
              {caption}
            </p>
          </div>
          <p className="hint">
            <kbd>Space</kbd> play/pause · <kbd>←</kbd> <kbd>→</kbd> step one frame · drag the view to orbit
          </p>
        </div>
      </section>
      <section className="panel" aria-label="Timeline and generation">
        {message !== null && (
          <div className="error" role="alert" data-testid="studio-message">
            <p>{message}</p>
            <button type="button" className="link" onClick={() => setMessage(null)}>
              Dismiss
            </button>
          </div>
        )}
        <GenerationBar
          session={run}
          blocked={problems.ok ? null : 'Fix the messages in the timeline first'}
          stale={stale}
          onGenerate={() => generate()}
          onCancel={() => session.cancel()}
          onRetryLoad={() => void session.load()}
          onBackend={onBackend}
          onUseOther={onUseOther}
        />
        <VocabularyPanel info={vocabulary} />
        {timeline.blocks.length === 0 && (
          <Suggestions ready={vocabulary?.ready ?? []} onPick={(t) => store.replace(t)} />
        )}
        <TimelinePanel
          timeline={timeline}
          problems={problems}
          canAdd={canAdd(timeline, LIMITS)}
          canUndo={canUndo}
          canRedo={canRedo}
          feedback={(block, i) => blockFeedback(feedback, block, i, (c) => pickCaption(i, c))}
          progress={progress}
          playingBlock={source.kind === 'generated' && !stale ? playingBlock : -1}
          readouts={stale ? null : readouts}
          reference={reference}
          actions={actions}
        />
        <MusicTrack
          track={track}
          busy={musicBusy}
          message={musicMessage}
          blocks={timeline.blocks.map((b) => b.durationS)}
          playhead={viewer?.playhead ?? null}
          active={source.kind === 'generated'}
          styles={danceStyles(info?.manifest ?? null)}
          onUpload={(f) => void onUpload(f)}
          onTempo={onTempo}
          onDance={onDance}
          onRemove={onRemoveMusic}
          onPlayer={onPlayer}
        />
        <ShareExportBar
          canShare={spec !== null && problems.ok}
          hasClip={run.clip !== null}
          share={share}
          imported={importState}
          exportBvh={onExportBvh}
          exportGlb={onExportGlb}
          onShare={() => void onShare()}
          onExportJson={onExportJson}
          onImport={(f) => void onImport(f)}
          onClearImport={() => {
            setImported(null);
            setImportState({ summary: null, error: null });
            if (source.kind === 'imported') setSource({ kind: 'take', id: takes[0].id });
          }}
        />
      </section>
    </main>
  );
}

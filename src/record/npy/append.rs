//! A `[frames, ...]` array that grows frame by frame and loads at any
//! moment.

use super::write::header_padded;
use super::{element_count, NpyElement, NpyError};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// Header size an appender reserves: room for the largest frame count.
fn appender_header(descr: &str, frame_shape: &[usize], frames: u64) -> Vec<u8> {
    let mut max_shape = vec![usize::MAX];
    max_shape.extend_from_slice(frame_shape);
    let room = header_padded(descr, &max_shape, 128).len();
    let mut shape = vec![frames as usize];
    shape.extend_from_slice(frame_shape);
    let h = header_padded(descr, &shape, room);
    debug_assert_eq!(h.len(), room);
    h
}

/// A `.npy` file of shape `[frames, ...frame_shape]` that grows frame by
/// frame and loads at any moment with the frames last flushed.
pub struct NpyAppender<T: NpyElement> {
    path: PathBuf,
    out: BufWriter<File>,
    frame_shape: Vec<usize>,
    frame_len: usize,
    /// Frames handed to [`NpyAppender::append`].
    frames: u64,
    /// Frames the header on disk counts.
    flushed: u64,
    scratch: Vec<u8>,
    _t: PhantomData<T>,
}

impl<T: NpyElement> NpyAppender<T> {
    /// Creates (or truncates) `path` with zero frames.
    pub fn create(path: &Path, frame_shape: &[usize]) -> Result<Self, NpyError> {
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(path)
            .map_err(|e| NpyError::io(path, e))?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        let h = appender_header(T::DESCR, frame_shape, 0);
        out.write_all(&h)
            .and_then(|_| out.flush())
            .map_err(|e| NpyError::io(path, e))?;
        Ok(NpyAppender {
            path: path.to_path_buf(),
            out,
            frame_shape: frame_shape.to_vec(),
            frame_len: element_count(frame_shape),
            frames: 0,
            flushed: 0,
            scratch: Vec::new(),
            _t: PhantomData,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Shape of one frame.
    pub fn frame_shape(&self) -> &[usize] {
        &self.frame_shape
    }

    /// Frames appended so far (flushed or not).
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Appends one frame of `frame_shape` values (C order). The header is
    /// updated by the next [`NpyAppender::flush`].
    pub fn append(&mut self, frame: &[T]) -> Result<(), NpyError> {
        if frame.len() != self.frame_len {
            return Err(NpyError::Shape {
                shape: self.frame_shape.clone(),
                expected: self.frame_len,
                got: frame.len(),
            });
        }
        self.scratch.clear();
        T::extend_le(frame, &mut self.scratch);
        self.out
            .write_all(&self.scratch)
            .map_err(|e| NpyError::io(&self.path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// Frames the header on disk counts.
    pub fn committed(&self) -> u64 {
        self.flushed
    }

    /// Writes every appended frame to the file, then rewrites the header's
    /// frame count, so the file on disk is a consistent array.
    pub fn flush(&mut self) -> Result<(), NpyError> {
        self.write_frames()?;
        self.commit()
    }

    /// Puts the appended frames' bytes into the file; the header still
    /// counts the frames of the last [`commit`](Self::commit).
    pub fn write_frames(&mut self) -> Result<(), NpyError> {
        let path = self.path.clone();
        self.out.flush().map_err(|e| NpyError::io(&path, e))
    }

    /// Rewrites the header to count every frame written. Call after
    /// [`write_frames`](Self::write_frames) succeeded.
    pub fn commit(&mut self) -> Result<(), NpyError> {
        if self.flushed == self.frames {
            return Ok(());
        }
        self.write_header(self.frames)?;
        self.flushed = self.frames;
        Ok(())
    }

    /// Whole frames the file holds now, after trying to write out what is
    /// buffered (which may fail half-way on a full disk).
    pub fn frames_on_disk(&mut self) -> u64 {
        let _ = self.out.flush();
        let header = appender_header(T::DESCR, &self.frame_shape, 0).len() as u64;
        let frame_bytes = (self.frame_len * std::mem::size_of::<T>()).max(1) as u64;
        let len = self.out.get_ref().metadata().map_or(0, |m| m.len());
        (len.saturating_sub(header) / frame_bytes).min(self.frames)
    }

    /// Goes back to `frames` whole frames (at most those the file holds,
    /// see [`frames_on_disk`](Self::frames_on_disk)): drops what is
    /// buffered, rewrites the header and cuts the file after the last of
    /// them. After a write error this leaves a file that agrees with its
    /// siblings; neither step needs free space.
    pub fn roll_back(&mut self, frames: u64) -> Result<(), NpyError> {
        let path = self.path.clone();
        let io = |e| NpyError::io(&path, e);
        let frames = frames.min(self.frames);
        // Discard the buffer without writing it (into_parts does not flush).
        let file = self.out.get_ref().try_clone().map_err(io)?;
        let old = std::mem::replace(&mut self.out, BufWriter::with_capacity(1 << 16, file));
        drop(old.into_parts());
        self.write_header(frames)?;
        let header = appender_header(T::DESCR, &self.frame_shape, frames).len() as u64;
        let bytes = header + frames * (self.frame_len * std::mem::size_of::<T>()) as u64;
        let file = self.out.get_mut();
        file.set_len(bytes).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        self.frames = frames;
        self.flushed = frames;
        Ok(())
    }

    fn write_header(&mut self, frames: u64) -> Result<(), NpyError> {
        let path = self.path.clone();
        let io = |e| NpyError::io(&path, e);
        let h = appender_header(T::DESCR, &self.frame_shape, frames);
        let file = self.out.get_mut();
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        file.write_all(&h).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        Ok(())
    }

    /// Flushes and asks the OS to put the file on disk.
    pub fn finish(mut self) -> Result<(), NpyError> {
        self.flush()?;
        self.out
            .get_ref()
            .sync_all()
            .map_err(|e| NpyError::io(&self.path, e))
    }
}

/// An appender dropped on its own commits what it holds. Files that must
/// agree with each other (a recording) are flushed or rolled back together
/// by their owner before they drop, which leaves this nothing to do.
impl<T: NpyElement> Drop for NpyAppender<T> {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

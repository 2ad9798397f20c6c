<edges>
    <!-- The ramp meets node M (the main road's centre line) from below its right lane: its
         last shape point lies a lane width under that lane, so the ramp ends beside it
         (where ego waits), not across both lanes. -->
    <edge id="AM" from="A" to="M" priority="3" numLanes="2" speed="22.22"/>
    <edge id="MB" from="M" to="B" priority="3" numLanes="2" speed="22.22"/>
    <edge id="RM" from="R" to="M" priority="1" numLanes="1" speed="16.67" shape="-180.00,-45.00 -60.00,-16.00 -25.00,-8.00 -5.00,-6.40"/>
</edges>

<edges>
    <edge id="AM" from="A" to="M" priority="3" numLanes="2" speed="22.22"/>
    <edge id="MB" from="M" to="B" priority="3" numLanes="2" speed="22.22"/>
    <edge id="RM" from="R" to="M" priority="1" numLanes="1" speed="16.67" shape="-180.00,-45.00 -60.00,-12.00 -20.00,-4.00"/>
</edges>
